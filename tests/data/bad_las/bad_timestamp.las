~Version
 VERS. 2.0 : CWLS LAS 2.0
 WRAP. NO : one line per step
~Well
 NULL. -999.25 : null value
 WELL. Test Well : well
~Curve
 TIME    .       : date time
 RPM     .rpm    : speed
 TQ      .kN.m   : torque
~ASCII
2024-05-01T12:00:00Z 100 10
noon 100 11
2024-05-01T12:00:02Z 100 12
