//! map_server map files (PGM/PNG + YAML). Filled in by the foundation work.
