"""Stage 4, jobs: one job = one config's episodes run by the engine (`run`) and recorded in one job
directory (`records`: atomic writes, provenance, config hash, what "complete" means)."""
