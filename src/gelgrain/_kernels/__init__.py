"""Pure numba kernels over float64/int64 arrays. Only the public modules call them."""
