"""Stage 6: the report (HTML page, rerun recording) rendered from stored results."""
