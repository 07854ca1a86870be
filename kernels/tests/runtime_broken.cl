// Deliberately broken: the runtime test checks that the build log names this
// file and line 5.
__kernel void broken(__global float* y) {
  uint i = get_global_id(0);
  y[i] = undeclared_symbol;
}
