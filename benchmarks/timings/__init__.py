"""Speed and memory on a named machine: each script times one part of the system and records it."""
