"""Running a study's chunks: the worker, local or cluster execution, the checkpoint store."""
