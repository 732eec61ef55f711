"""The rival feature selectors of the paper's evaluation (our own implementations).

- :mod:`featsel.rivals.discretize` -- Fayyad-Irani MDL discretisation (Weka's supervised Discretize)
- :mod:`featsel.rivals.search` -- best-first forward search (Weka's BestFirst -D 1 -N 5)
- :mod:`featsel.rivals.cfs` -- CFS (Weka's CfsSubsetEval)
- :mod:`featsel.rivals.consistency` -- consistency subset evaluation (Weka's ConsistencySubsetEval)
- :mod:`featsel.rivals.sfs_entropy` -- unsupervised SFS with the paper's entropy criterion
"""
