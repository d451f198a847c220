"""The master loop runtime: one core cycle (cycle), the runners that run it between env steps in lockstep, on a
thread or in a process of its own (runner, loop, loop_process), who moves the hands (operators, targets), the
scripted teleop (scripted) and the teleop system as a Gymnasium env (env)."""
