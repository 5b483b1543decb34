// A user domain for `--mesh` (meshes/README.md "User meshes"): a stadium, two semicircles of
// radius 1 joined by straight sides of length 0.6 (a C1 curve: the tangent turns continuously,
// the curvature jumps from 1 to 0 where arc and side meet), with two elliptic rigid cores placed
// point-symmetrically about the origin: centres (+-0.45, 0), semi-axes 0.15 x 0.075, both long
// axes at +30 degrees. Element size 0.05 on the cores, growing to 0.1 at 0.3 from them.

R = 1.0;      // radius of the round ends (the unit of length, like b of the built-in ellipse)
s = 0.3;      // half the length of the straight sides
xc = 0.45;    // the cores' centres (+-xc, 0)
ac = 0.15;    // their semi-axes
bc = 0.075;
phi = Pi / 6; // their long axes' angle
h = 0.1;      // bulk element size
hc = 0.05;    // element size on the cores

// the stadium, counter-clockwise, each round end in two arcs (a gmsh arc is less than Pi)
Point(1) = {s, 0, 0, h};
Point(2) = {-s, 0, 0, h};
Point(3) = {s, -R, 0, h};
Point(4) = {s + R, 0, 0, h};
Point(5) = {s, R, 0, h};
Point(6) = {-s, R, 0, h};
Point(7) = {-s - R, 0, 0, h};
Point(8) = {-s, -R, 0, h};
Circle(1) = {3, 1, 4};
Circle(2) = {4, 1, 5};
Line(3) = {5, 6};
Circle(4) = {6, 2, 7};
Circle(5) = {7, 2, 8};
Line(6) = {8, 3};
Curve Loop(1) = {1, 2, 3, 4, 5, 6};

// core k (k = 0, 1) centred at (+-xc, 0), four quarter arcs of the ellipse
For k In {0 : 1}
  sign = 1 - 2 * k;
  cx = sign * xc;
  p = 100 + 10 * k;
  Point(p) = {cx, 0, 0, hc};
  // the ends of the axes: +long, +short, -long, -short (the pair is point-symmetric: core 2 is
  // core 1 turned by 180 degrees about the origin)
  Point(p + 1) = {cx + sign * ac * Cos(phi), sign * ac * Sin(phi), 0, hc};
  Point(p + 2) = {cx - sign * bc * Sin(phi), sign * bc * Cos(phi), 0, hc};
  Point(p + 3) = {cx - sign * ac * Cos(phi), -sign * ac * Sin(phi), 0, hc};
  Point(p + 4) = {cx + sign * bc * Sin(phi), -sign * bc * Cos(phi), 0, hc};
  c = 10 + 10 * k;
  Ellipse(c + 1) = {p + 1, p, p + 1, p + 2};
  Ellipse(c + 2) = {p + 2, p, p + 1, p + 3};
  Ellipse(c + 3) = {p + 3, p, p + 1, p + 4};
  Ellipse(c + 4) = {p + 4, p, p + 1, p + 1};
  // the same nodes on both cores, point for point
  Transfinite Curve{c + 1 : c + 4} = 5;
  Curve Loop(2 + k) = {c + 1 : c + 4};
EndFor

Plane Surface(1) = {1, 2, 3};

// the size: hc on the cores, growing linearly to h over 0.3
Field[1] = Distance;
Field[1].CurvesList = {11 : 14, 21 : 24};
Field[1].Sampling = 100;
Field[2] = Threshold;
Field[2].InField = 1;
Field[2].SizeMin = hc;
Field[2].SizeMax = h;
Field[2].DistMin = 0;
Field[2].DistMax = 0.3;
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeFromCurvature = 0;

Physical Surface("medium") = {1};
Physical Curve("outer") = {1 : 6};
Physical Curve("core1") = {11 : 14};
Physical Curve("core2") = {21 : 24};
