"""Stage 1, conf/ -> config: the schema (`schema`), its checks (`validate`), plug-in specs
(`plugins`) and composition (`compose`). Imports nothing else of museum_lab."""
