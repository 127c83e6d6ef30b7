"""A job's run folder (the worker's work directory) as a downloadable tarball."""
