# Cross-process and host-level tests (unit tests live next to their code).
