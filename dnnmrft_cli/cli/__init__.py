"""The command line on top of the pipeline: thin commands over the library."""
