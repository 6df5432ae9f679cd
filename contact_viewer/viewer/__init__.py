"""Everything Rerun: entity paths, logging a bag into a recording, sinks. The only rerun importer."""
