// A pocketed housing: a block with two pockets whose floors lie in one plane and share a wall
// face, a round boss in the first pocket with a hex nut trap, a cross shaft bore lying along X
// with a groove, and a rounded lid seat from a torus.
$fn = 48;
difference() {
  union() {
    cube([80, 50, 30]);
  }
  translate([5, 5, 12]) cube([35, 40, 19]);    // pocket 1, floor at z = 12
  translate([40, 5, 12]) cube([35, 40, 19]);   // pocket 2, same floor, sharing the face x = 40
  translate([-1, 25, 6]) rotate([0, 90, 0]) cylinder(h = 82, r = 4);  // cross bore along X
  translate([60, 25, 6]) rotate([0, 90, 0]) rotate_extrude() translate([4, 0]) circle(r = 1.5); // groove
}
// The boss stands on pocket 1's floor (union after the difference: its base is coplanar).
translate([22, 25, 12]) difference() {
  cylinder(h = 10, r = 8);
  translate([0, 0, 4]) cylinder(h = 7, r = 5, $fn = 6);  // hex nut trap
}
