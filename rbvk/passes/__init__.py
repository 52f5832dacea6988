"""One module per GPU pass. A pass creates its pipelines in `__init__` and only records
commands in `record()`; it never allocates while recording."""
