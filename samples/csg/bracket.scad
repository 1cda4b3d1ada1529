// An L-bracket: base plate and upright (sharing a face), two counterbored through holes in the
// base, a slot in the upright and a triangular gusset from a linear_extrude of a polygon.
$fn = 48;
difference() {
  union() {
    cube([60, 40, 8]);                       // base
    translate([0, 0, 8]) cube([10, 40, 42]); // upright, standing on the base's top face
    // Gusset: a right triangle in XZ, extruded 6 mm along Y (rotated so its profile stands up).
    translate([10, 23, 8]) rotate([90, 0, 0])
      linear_extrude(height = 6) polygon([[0, 0], [30, 0], [0, 30]]);
  }
  for (x = [25, 48]) translate([x, 12, -1]) {
    cylinder(h = 10, r = 3.2);                // through hole
    translate([0, 0, 5]) cylinder(h = 4, r = 5.5);  // counterbore, floor 4 mm from the top
  }
  translate([-1, 12, 25]) cube([12, 16, 15]); // slot through the upright
  translate([20, -1, 6]) cube([45, 6, 3]);    // a step cut flush with the front and the top
}
