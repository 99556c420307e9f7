"""Real-time runtime: process set-up, host checks, shared memory and the loop."""
