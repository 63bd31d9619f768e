~Version
 VERS. 2.0 : LAS
~Curve
 this line has no dot or colon at all
~ASCII
0 1
