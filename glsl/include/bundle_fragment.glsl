// The interface every bundle fragment stage declares, used or not, so all variants
// match the vertex/tessellation front end exactly (no unconsumed outputs).
#ifndef RBVK_BUNDLE_FRAGMENT_GLSL
#define RBVK_BUNDLE_FRAGMENT_GLSL

layout(location = 0) noperspective in float v_depth;
layout(location = 1) flat in uint v_prim;

#endif
