"""The book's question definitions, one file per exercise notebook (see :mod:`lib.grading.spec`)."""
