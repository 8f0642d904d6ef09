"""The project's experiments: the study runner, the report and the one-off studies.

Every script is a module of this package, run from the repository's root as
``python -m experiments.<name>`` (``python -m experiments.study --list``,
``python -m experiments.reproduction``); :mod:`experiments.runner` is the study runner and
:mod:`experiments.reporting` the report.
"""
