"""The application layer: the workflows that read or write the workspace.

The stages below (``logs``, ``mrft``, ``identification``, ``tuning``, ``sim``,
``report``) take and return objects and never touch the workspace; these functions
gather a stage's inputs from the workspace (identified processes, stored tunings,
earlier results), call the stage, and store what it returns. The library's public calls
(:mod:`dnnmrft_cli`) and the command line both call them, so a command and its library
call give the same result.
"""
