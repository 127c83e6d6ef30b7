"""The project's vocabularies, one module each: the names and constants that the CLI, the pipeline, the lab's
backend, its frontend (through the API's meta endpoint) and the benchmarks share. Code imports them from here
instead of spelling a literal copy (``tests/test_vocabulary.py`` greps for copies).

A ground-floor package: it imports nothing of ``fardp``, so every layer may import it."""
