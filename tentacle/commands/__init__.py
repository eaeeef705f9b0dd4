"""Sub-commands of the ``tentacle`` command line, one module each."""
