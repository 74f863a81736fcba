"""Config files: TOML documents read once into the frozen specs of the jobs.

One module per job kind (:mod:`~rexfs.config.search`, :mod:`~rexfs.config.closure`,
:mod:`~rexfs.config.reach`, :mod:`~rexfs.config.grasp`) and one for sweep files
(:mod:`~rexfs.config.sweep`), each a pydantic model of the document and a ``parse`` into the spec its
job runs; what they share (reading TOML, field types, every problem reported at once, JSON Schema)
is :mod:`~rexfs.config.common`.
"""
