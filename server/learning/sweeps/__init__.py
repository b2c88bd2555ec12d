"""Sweeps: learner parameters × seeds × tasks searched on Ray (DESIGN.md §5, §6, §8).

The package's modules, one job each: :mod:`.params` (the searchable parameters and a
point's learner and practice parameters), :mod:`.spec` (a spec checked), :mod:`.trial`
(one trial), :mod:`.runtime` (the embedded Ray or a cluster), :mod:`.sweep` (the sweep:
Ray Tune's search, the trials on Ray actors; the job entry), :mod:`.results` (CSV and
figure), :mod:`.presets` (the best's preset) and :mod:`.cli` (``airship-studio sweep``).
Only :mod:`.sweep` and :mod:`.runtime` import Ray, inside their functions.

A sweep spec (TOML or JSON, :func:`.spec.parse_spec`) names a search space over the
learner's parameters (:data:`.params.PARAMETERS`), the tasks every trial flies, the
practice seeds and a search: ``grid`` (every combination of listed values),
``random`` (``samples`` points drawn) or ``optuna`` (``samples`` points chosen
by Optuna's TPE, through Ray Tune's ``OptunaSearch``). The space is a
:class:`learner.search.Space`, the one kind of space the learner's own
automatic choice searches (:mod:`learner.airship.tuning`).

A trial (:func:`.trial.run_trial`) trains a learner from the pilot recordings with
the trial's parameters, practises each task ``practice.flights`` times per
seed when asked (:func:`learner.airship.practice.practise`), and flies each
task greedily: its score is the mean whole-task return (Eq. 2.1) over tasks ×
seeds (higher is better), with the share reached and each task's return.

Where it runs (:func:`.runtime.ray_runtime`): an embedded Ray started for the sweep and
stopped after it (``num_cpus`` the machine's cores, a 200 MB object store, no
dashboard; :mod:`server.learning.ray_reaper` ends every Ray process if the
sweep's process dies), or an existing cluster at ``address`` / ``RAY_ADDRESS``.

Results (:func:`.sweep.run_sweep`): every trial's row in ``results.csv`` and a figure
``results.png`` (each trial's score, the best so far, the defaults) in
``<recordings>/sweeps/<name>-<time>/``; the best parameters saved as the
learner preset ``<recordings>/presets/<name>.json`` that ``POST /api/training``
and `airship-studio train --preset` accept (:func:`.presets.load_preset`).
"""

from __future__ import annotations

from server.learning.sweeps.params import PARAMETERS, learner_params, practice_params
from server.learning.sweeps.presets import list_presets, load_preset, presets_dir
from server.learning.sweeps.runtime import ray_runtime
from server.learning.sweeps.spec import SEARCHES, SweepSpec, load_spec_file, parse_spec
from server.learning.sweeps.sweep import run_sweep, sweep_job
from server.learning.sweeps.trial import METRIC, read_demonstrations, run_trial

__all__ = [
    "METRIC",
    "PARAMETERS",
    "SEARCHES",
    "SweepSpec",
    "learner_params",
    "list_presets",
    "load_preset",
    "load_spec_file",
    "parse_spec",
    "practice_params",
    "presets_dir",
    "ray_runtime",
    "read_demonstrations",
    "run_sweep",
    "run_trial",
    "sweep_job",
]
