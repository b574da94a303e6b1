"""End-to-end workflows: the demo report, the LMI report, the Bo105 study."""
