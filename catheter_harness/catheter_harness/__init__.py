"""Run the stack's entry points as processes and watch them from outside: the demo's, the tests' and the benches' harness."""
