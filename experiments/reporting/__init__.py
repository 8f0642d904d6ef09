"""The study's report, recomputed from ``docs/results/`` alone (the library behind
``python -m experiments.study_report`` and ``python -m experiments.reproduction``).

One concept per module, in five layers; a module imports only from the layers below its own
(:data:`LAYERS`, checked by the tests):

1. records: :mod:`.records` (the run record ``run_meta.json``, shared with the runner),
   :mod:`.results` (reading the committed result folders, :class:`~.results.RunResult`),
   :mod:`.paper` (the paper's numbers and the public SAC references, transcribed, not
   measured), :mod:`.formatting` (how a number, a name and a table are written);
2. statistics: :mod:`.statistics` (pure functions of per-seed scores: rliable, scipy, arch
   bootstraps), :mod:`.survival` (time to reach a level, censored runs kept: Kaplan-Meier
   medians), :mod:`.scores` (the per-seed scores of one run);
3. claims: :mod:`.claims` (the paper's claims with their numbers and readings);
4. markdown: :mod:`.markdown` (the tables), :mod:`.reaching` (the tables of time to reach a
   level, censored seeds kept), :mod:`.figures` (the learning curves, PNG);
5. document: :mod:`.report` (one study's report folder), :mod:`.crosstask` (BIER against
   CER across the MuJoCo tasks: the report ``cross-task``), :mod:`.document`
   (``docs/REPRODUCTION.md``).
"""

#: The report's layers, bottom first: a module imports only modules of earlier layers
#: (and of its own layer that are listed before it).
LAYERS = (
    ("records", ("records", "results", "paper", "formatting")),
    ("statistics", ("statistics", "survival", "scores")),
    ("claims", ("claims",)),
    ("markdown", ("markdown", "reaching", "figures")),
    ("document", ("report", "crosstask", "document")),
)
