"""Config files: TOML documents read once into the frozen specs of the jobs."""
