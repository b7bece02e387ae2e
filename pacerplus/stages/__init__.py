"""Pipeline stages; each depends on pacerplus.pipeline, never on another stage."""
