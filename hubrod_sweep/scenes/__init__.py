"""The scenes: what each one's case takes and gives, and the modes scene's eigenproblem."""
