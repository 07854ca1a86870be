// LD_PRELOAD shim that times toftracer's OpenCL calls, fsync and rename, and
// prints one line each to stderr (BENCHMARKS.md, "Start-up and the time outside kernels": the gaps
// between tiles, the start-up's parts, the output's tail). Not built by CMake:
//   gcc -O2 -shared -fPIC bench/cl_shim.c -o /tmp/cl_shim.so -ldl
//   LD_PRELOAD=/tmp/cl_shim.so build/toftracer --quiet scene.pbrt 2>&1 | grep shim
// Times are milliseconds since the shim loaded ("at"); "launch at" marks each
// kernel enqueue, "clFinish d ms at t" a wait that ended at t + d.
#define _GNU_SOURCE
#define CL_TARGET_OPENCL_VERSION 300
#include <CL/cl.h>
#include <dlfcn.h>
#include <stdio.h>
#include <time.h>
static double now(){struct timespec t;clock_gettime(CLOCK_MONOTONIC,&t);return t.tv_sec+t.tv_nsec*1e-9;}
static double t0; __attribute__((constructor)) static void init(){t0=now();}
static double kern_total; static int kern_n;
#define REAL(name) static __typeof__(name)* real; if(!real) real=(__typeof__(name)*)dlsym(RTLD_NEXT,#name);
cl_int clBuildProgram(cl_program p, cl_uint n, const cl_device_id* d, const char* o, void (*cb)(cl_program,void*), void* u){
 REAL(clBuildProgram); double a=now(); cl_int r=real(p,n,d,o,cb,u); double b=now();
 fprintf(stderr,"[shim] clBuildProgram %.1f ms (at %.1f)\n",(b-a)*1e3,(a-t0)*1e3); return r;}
cl_program clCreateProgramWithBinary(cl_context c, cl_uint n, const cl_device_id* d, const size_t* l, const unsigned char** bin, cl_int* st, cl_int* e){
 REAL(clCreateProgramWithBinary); double a=now(); cl_program r=real(c,n,d,l,bin,st,e); double b=now();
 fprintf(stderr,"[shim] clCreateProgramWithBinary %zu bytes %.1f ms (at %.1f)\n",l[0],(b-a)*1e3,(a-t0)*1e3); return r;}
cl_int clGetPlatformIDs(cl_uint n, cl_platform_id* p, cl_uint* np){
 REAL(clGetPlatformIDs); double a=now(); cl_int r=real(n,p,np); double b=now();
 fprintf(stderr,"[shim] clGetPlatformIDs %.1f ms (at %.1f)\n",(b-a)*1e3,(a-t0)*1e3); return r;}
cl_kernel clCreateKernel(cl_program p, const char* name, cl_int* e){
 REAL(clCreateKernel); double a=now(); cl_kernel r=real(p,name,e); double b=now();
 kern_total+=b-a; kern_n++; if(b-a>0.001) fprintf(stderr,"[shim] clCreateKernel %s %.1f ms\n",name,(b-a)*1e3); return r;}
cl_context clCreateContext(const cl_context_properties* pr, cl_uint n, const cl_device_id* d, void (*cb)(const char*,const void*,size_t,void*), void* u, cl_int* e){
 REAL(clCreateContext); double a=now(); cl_context r=real(pr,n,d,cb,u,e); double b=now();
 fprintf(stderr,"[shim] clCreateContext %.1f ms (at %.1f)\n",(b-a)*1e3,(a-t0)*1e3); return r;}
cl_int clEnqueueNDRangeKernel(cl_command_queue q, cl_kernel k, cl_uint w, const size_t* o, const size_t* g, const size_t* l, cl_uint ne, const cl_event* ev, cl_event* e){
 REAL(clEnqueueNDRangeKernel); static int first=1; fprintf(stderr,"[shim] launch at %.2f\n",(now()-t0)*1e3); return real(q,k,w,o,g,l,ne,ev,e);}
__attribute__((destructor)) static void fin(){fprintf(stderr,"[shim] exit at %.1f\n",(now()-t0)*1e3);}
static double fill_bytes; static int nfill;
cl_int clEnqueueFillBuffer(cl_command_queue q, cl_mem b, const void* p, size_t ps, size_t off, size_t sz, cl_uint n, const cl_event* w, cl_event* e){
 REAL(clEnqueueFillBuffer); fill_bytes+=sz; nfill++; fprintf(stderr,"[shim] fill %zu KiB ps %zu at %.1f\n",sz>>10,ps,(now()-t0)*1e3); return real(q,b,p,ps,off,sz,n,w,e);}
__attribute__((destructor)) static void fin2(){fprintf(stderr,"[shim] fills %d, %.1f MiB\n",nfill,fill_bytes/1048576);}
cl_int clFinish(cl_command_queue q){ REAL(clFinish); double a=now(); cl_int r=real(q); double b=now(); fprintf(stderr,"[shim] clFinish %.1f ms at %.1f\n",(b-a)*1e3,(a-t0)*1e3); return r;}
cl_int clWaitForEvents(cl_uint n, const cl_event* e){ REAL(clWaitForEvents); double a=now(); cl_int r=real(n,e); double b=now(); if(b-a>0.0005) fprintf(stderr,"[shim] clWaitForEvents %.1f ms at %.1f\n",(b-a)*1e3,(a-t0)*1e3); return r;}
cl_int clEnqueueReadBuffer(cl_command_queue q, cl_mem m, cl_bool bl, size_t off, size_t sz, void* p, cl_uint n, const cl_event* w, cl_event* e){ REAL(clEnqueueReadBuffer); double a=now(); cl_int r=real(q,m,bl,off,sz,p,n,w,e); double b=now(); fprintf(stderr,"[shim] read %zu KiB %.1f ms at %.1f\n",sz>>10,(b-a)*1e3,(a-t0)*1e3); return r;}
cl_int clEnqueueWriteBuffer(cl_command_queue q, cl_mem m, cl_bool bl, size_t off, size_t sz, const void* p, cl_uint n, const cl_event* w, cl_event* e){ REAL(clEnqueueWriteBuffer); double a=now(); cl_int r=real(q,m,bl,off,sz,p,n,w,e); double b=now(); fprintf(stderr,"[shim] write %zu KiB %.1f ms at %.1f\n",sz>>10,(b-a)*1e3,(a-t0)*1e3); return r;}
void* clEnqueueMapBuffer(cl_command_queue q, cl_mem m, cl_bool bl, cl_map_flags f, size_t off, size_t sz, cl_uint n, const cl_event* w, cl_event* e, cl_int* er){ REAL(clEnqueueMapBuffer); double a=now(); void* r=real(q,m,bl,f,off,sz,n,w,e,er); double b=now(); if(b-a>0.0005) fprintf(stderr,"[shim] map %zu KiB %.1f ms at %.1f\n",sz>>10,(b-a)*1e3,(a-t0)*1e3); return r;}
#include <unistd.h>
int fsync(int fd){ static int (*real)(int); if(!real) real=dlsym(RTLD_NEXT,"fsync"); double a=now(); int r=real(fd); double b=now(); fprintf(stderr,"[shim] fsync %.1f ms at %.1f\n",(b-a)*1e3,(a-t0)*1e3); return r;}
int rename(const char* x, const char* y){ static int (*real)(const char*,const char*); if(!real) real=dlsym(RTLD_NEXT,"rename"); double a=now(); int r=real(x,y); double b=now(); fprintf(stderr,"[shim] rename %.1f ms at %.1f\n",(b-a)*1e3,(a-t0)*1e3); return r;}
