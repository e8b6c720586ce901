"""The application layer: command line, run orchestration, batches, inspect and report."""
