"""Learning: training (and the learner store), missions, practice, and the process job
runner they run on."""
