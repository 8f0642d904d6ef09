"""The study runner behind ``python -m experiments.study``, one concept per module, in the order a
study goes through them:

- :mod:`.grids`: every study as data (runs: preset, overrides, seed, label);
- :mod:`.commands`: the ``torchrl-bier train`` / ``evaluate`` command lines of a run;
- :mod:`.work`: a job as a worker sees it (its steps), and :func:`~.work.execute`;
- :mod:`.attempts`: the run folder's attempt log (heartbeats, wall times, killed attempts);
- :mod:`.processes`: the commands' subprocesses (one torch thread, logged, stoppable);
- :mod:`.provenance`: the machine and the code an attempt runs on;
- :mod:`.executors`: the executor interface and the local executor;
  :mod:`.ray_executor`: the Ray executor (optional extra ``cluster``);
  :mod:`.executor_choice`: the executor ``--executor`` names;
- :mod:`.costs`: what a run costs, from the runs like it; :mod:`.deadline`: which job may
  start when its turn comes (``--start-until``, ``--finish-by``, drain);
- :mod:`.collect`: the driver copies a finished run's small outputs into ``docs/results``;
  :mod:`.git_commit`: and commits that folder alone; the record it writes is
  :mod:`experiments.reporting.records` (shared with the report);
- :mod:`.study_runner`: one study's jobs, states and collection; :mod:`.jobs`: a job and its
  outcome; :mod:`.queue`: the loop that joins them (:func:`~.queue.run_studies`).

The worker's side (:mod:`.work`, :mod:`.attempts`, :mod:`.processes`, :mod:`.provenance`)
imports neither torch nor the grids, so a Ray worker starts light.
"""
