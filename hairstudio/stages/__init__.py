"""The reconstruction's stages, one module each (DESIGN.md's stage table), and the graph
that wires them (:mod:`hairstudio.stages.graph`)."""
