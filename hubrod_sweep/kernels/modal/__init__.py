"""The modal method: the prescribed scene propagated exactly, mode by mode, in fixed axes."""
