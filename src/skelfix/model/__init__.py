"""What a body is, with no I/O: topologies, recordings, frames, rotations, mappings, metrics."""
