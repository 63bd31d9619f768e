~Version
 VERS. 2.0 : CWLS LAS 2.0
 WRAP. NO : one line per step
~Well
 NULL. -999.25 : null value
 WELL. Test Well : well
~Curve
 TIME    .kg     : time
 RPM     .rpm    : speed
 TQ      .kN.m   : torque
~ASCII
0 100 10
1 100 11
