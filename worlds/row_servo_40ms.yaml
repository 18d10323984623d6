# Issue 10's table: a 40 ms servo transport delay (ArduPilot's Blade 360 model; its conventional
# heli model has 50 ms) instead of the default 10 ms, before the same second-order servos, all
# else the default truer helicopter. No pad and no start: the mission's survey and start, so
#   gcs run --mission missions/slope60.yaml --world worlds/row_servo_40ms.yaml --lockstep
# (docs/worlds.md, "What the shipped worlds give").
name: row_servo_40ms
airframe:
  servo_delay_s: 0.040
