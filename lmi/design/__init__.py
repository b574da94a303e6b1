"""Certified LMI designs: build (:mod:`lmi.formulations`), solve (:mod:`lmi.backends`), certify."""
