// A stepped flange: a rotate_extrude profile (hub on a disc), a central bore with a keyway,
// and a bolt circle of six holes.
$fn = 64;
difference() {
  rotate_extrude() polygon([[0, 0], [40, 0], [40, 8], [18, 8], [18, 24], [0, 24]]);
  translate([0, 0, -1]) cylinder(h = 30, r = 8);          // bore
  translate([6, -2.5, -1]) cube([5, 5, 30]);              // keyway, sharing the bore's axis plane
  for (a = [0 : 60 : 300]) rotate([0, 0, a]) translate([30, 0, -1]) cylinder(h = 12, r = 3.5);
  translate([0, 0, 20]) cylinder(h = 5, r1 = 8, r2 = 12); // chamfer cone at the hub's top
}
