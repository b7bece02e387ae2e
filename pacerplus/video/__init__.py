"""Plain video in: `pacerplus import-video` (source -> detector -> tracker -> camera -> boxes -> log)."""
