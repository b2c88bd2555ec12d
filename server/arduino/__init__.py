"""The RC reader sketch (``rc_reader.ino``), its build (``Makefile``) and the simulated
board that runs it (``simboard.c`` on libsimavr, driven from Python by :mod:`.board`)."""
