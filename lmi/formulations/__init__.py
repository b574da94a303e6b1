"""LMIs as written in the papers, built as data (:class:`lmi.problem.SDP`), never solved here."""
