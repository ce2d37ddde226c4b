# Ideal sensors and still water: what the plant uses with environment_file:=ideal
# (tests that compare against exact physics use it).
sensor_errors:
  enabled: false
ocean_current:
  enabled: false
