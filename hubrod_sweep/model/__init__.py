"""The rod: mode shapes, the matrices M, K0, a, exact frequencies, modal bases."""
