"""The numerics several stages share, below every stage (the lowest layer of relayid).

Plain functions of numpy arrays and numbers, knowing no record: integrals and interpolation of
sampled signals (:mod:`.integrate`), Student's t quantile and log-scale intervals
(:mod:`.stats`), the exact responses of the model structures to an input held between
arbitrary instants (:mod:`.lti`), the fundamental's Fourier coefficient over many windows
(:mod:`.fourier`) and the stray timestamps of a recording (:mod:`.stray`).  They import
nothing of relayid but :mod:`relayid.errors`.
"""
