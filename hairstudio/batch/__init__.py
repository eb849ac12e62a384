"""``hairstudio batch``: many subjects reconstructed on dask.distributed.

``subjects`` finds the subjects (a folder of project folders, or a CSV / JSON manifest) and
hashes each one's inputs; ``tasks`` is what a worker runs for one subject (a reconstruction
into a hidden folder, renamed into place when complete); ``run`` starts or joins the
cluster, skips the subjects already done with the same inputs, and writes ``batch.json`` and
``batch.csv``.
"""
