# A node that fails at once, restarted three times with a doubling back-off.
graph: launch_it_respawn
nodes:
  - name: flaky
    exec: launch_probe_a
    params: {run_s: 0, exit_code: 3}
    respawn: {max_tries: 3, backoff_s: 0.2, backoff_max_s: 5}
