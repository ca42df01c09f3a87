"""Analysis of packings: contacts, clusters, percolation, rigidity, elasticity."""
