"""The shipped models (data only): network weights, class tables, model card, manifest.

Installed as the package ``dnnmrft_cli.models``; read through
:mod:`dnnmrft_cli.identification.model_files`, which checks every file's sha256.
"""
