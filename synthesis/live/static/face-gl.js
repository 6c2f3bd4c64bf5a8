// The AAM drawn with WebGL 2, as synthesis.features.aam.AAM.render draws it in Python over recorded frames.
// The server sends y; the face is drawn here, in two passes:
//  1. the image of the motion y . box_basis in the reference box, texel for texel: the basis is packed four
//     parameters to an RGBA32UI texel (the r, g, b bytes of each), so a pixel costs one fetch per four
//     parameters, unfiltered; on a large face (face.motion_sub 2) at half the box's resolution;
//  2. the mesh of y (mesh_origin + y . mesh_basis at the mean pose, put at the background frame's head
//     pose) textured with box_mean + that motion, opaque inside the landmarks and fading into the frame
//     across the mesh's margin.
// Software WebGL (headless Chromium's SwiftShader) pays for every pixel's every fetch: this costs about a
// third of one pass over the full basis (docs/live.md).
// The background is a loop of the talker's own frames at rest (synthesis/live/loop.py), played forward and
// back, each with its head pose; or the canvas frame alone.

const QUAD_VS = `#version 300 es
in vec2 a_pos;
out vec2 v_uv;
void main() { v_uv = vec2(a_pos.x * 0.5 + 0.5, 0.5 - a_pos.y * 0.5); gl_Position = vec4(a_pos, 0.0, 1.0); }`;

const IMAGE_FS = `#version 300 es
precision highp float;
precision highp int;
precision highp usampler2DArray;
uniform usampler2DArray u_basis;  // layer k, pixel p: parameters 4k .. 4k + 3, each r | g << 8 | b << 16
uniform float u_y[64];            // parameter i times its quantisation scale (0 past n)
uniform int u_layers;
uniform vec2 u_code;              // stored = motion * u_code.x + u_code.y (a float target: 1, 0)
out vec4 o;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);  // the framebuffer is the motion image: pixel p is texel p
  vec3 c = vec3(0.0);
  for (int k = 0; k < 16; k++) {
    if (k >= u_layers) break;
    uvec4 t = texelFetch(u_basis, ivec3(p, k), 0);
    for (int w = 0; w < 4; w++) {
      uint u = t[w];
      c += u_y[4 * k + w] * (vec3(float(u & 255u), float((u >> 8) & 255u), float((u >> 16) & 255u)) - 128.0);
    }
  }
  o = vec4(c * u_code.x + u_code.y, 1.0);
}`;

const MESH_VS = `#version 300 es
in vec2 a_pos;    // vertex on the canvas, px
in vec2 a_ref;    // the same vertex in the reference shape, px
in float a_alpha; // 1 at a landmark, 0 at a margin point
uniform vec2 u_canvas;
uniform vec4 u_box;     // reference box x0, y0, width, height, px
uniform vec2 u_motion_size;  // the motion image's size in box px (its texels times its subsampling)
out vec2 v_uv;
out vec2 v_uv_motion;
out float v_alpha;
void main() {
  vec2 p = (a_pos + 0.5) / u_canvas;  // pixel centres at integer + 0.5, as in cv2.remap
  gl_Position = vec4(p.x * 2.0 - 1.0, 1.0 - p.y * 2.0, 0.0, 1.0);
  v_uv = (a_ref - u_box.xy + 0.5) / u_box.zw;
  v_uv_motion = (a_ref - u_box.xy + 0.5) / u_motion_size;
  v_alpha = a_alpha;
}`;

const MESH_FS = `#version 300 es
precision highp float;
uniform sampler2D u_mean;    // the box image at y = 0, 8-bit
uniform sampler2D u_motion;  // pass 1's image
uniform vec2 u_code;
in vec2 v_uv;
in vec2 v_uv_motion;
in float v_alpha;
out vec4 o;
void main() {
  vec3 motion = (texture(u_motion, v_uv_motion).rgb - u_code.y) / u_code.x;
  o = vec4(clamp(texture(u_mean, v_uv).rgb + motion / 255.0, 0.0, 1.0), smoothstep(0.0, 1.0, v_alpha));
}`;

const BG_FS = `#version 300 es
precision highp float;
precision highp sampler2DArray;
uniform sampler2DArray u_frames;
uniform float u_layer;
in vec2 v_uv;
out vec4 o;
void main() { o = vec4(texture(u_frames, vec3(v_uv, u_layer)).rgb, 1.0); }`;

function program(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  return p;
}

function uniforms(gl, prog, names) {
  return Object.fromEntries(names.map((n) => [n, gl.getUniformLocation(prog, n)]));
}

// The loop's frame at time t ms: forward, then back, so the loop has no seam.
export function loopFrame(tMs, frames, fps) {
  if (frames < 2) return 0;
  const cycle = 2 * (frames - 1);
  const i = Math.floor(tMs / 1000 * fps) % cycle;
  return i < frames ? i : cycle - i;
}

export class FaceGL {
  // The loop's frames come as JPEGs: decoded before the face can be drawn.
  static async create(canvas, face, blob) {
    const opts = { colorSpaceConversion: "none", premultiplyAlpha: "none" };
    const frames = await Promise.all(face.blob.loop_frames.map(({ offset, length }) =>
      createImageBitmap(new Blob([new Uint8Array(blob, offset, length)], { type: "image/jpeg" }), opts)));
    return new FaceGL(canvas, face, blob, frames);
  }

  constructor(canvas, face, blob, frames) {
    const gl = canvas.getContext("webgl2", { alpha: false, antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL 2");
    this.gl = gl;
    this.face = face;
    const [w, h] = face.canvas;
    canvas.width = w;
    canvas.height = h;
    this.n = face.n_params;
    this.vertices = face.mesh_origin.length;
    this.origin = Float32Array.from(face.mesh_origin.flat());
    this.meshBasis = face.mesh_basis.map((row) => Float32Array.from(row));
    this.poses = face.loop.poses; // per loop frame [[a, b, tx], [c, d, ty]]: mean pose -> frame
    this.shape = new Float32Array(this.vertices * 2); // at the mean pose
    this.placed = new Float32Array(this.vertices * 2); // on the canvas
    this.shownLoop = -1;
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);

    this.quadBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quadBuf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]), gl.STATIC_DRAW);

    // the background: the loop's frames, one layer each
    this.bg = program(gl, QUAD_VS, BG_FS);
    this.bgU = uniforms(gl, this.bg, ["u_frames", "u_layer"]);
    this.framesTex = this._texture(gl.TEXTURE_2D_ARRAY, gl.LINEAR);
    gl.texStorage3D(gl.TEXTURE_2D_ARRAY, 1, gl.RGB8, w, h, frames.length);
    frames.forEach((bitmap, k) => gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, k, w, h, 1, gl.RGB, gl.UNSIGNED_BYTE, bitmap));

    // pass 1: the image of the motion, into a texture of its own: half floats where the browser can draw
    // into them, else 8 bits holding motion / 510 + 0.5 (2 grey levels a step)
    const [, , bw, bh] = face.box;
    const [mw, mh] = face.motion_size;
    this.image = program(gl, QUAD_VS, IMAGE_FS);
    this.imageU = uniforms(gl, this.image, ["u_basis", "u_y", "u_layers", "u_code"]);
    this.layers = Math.ceil(this.n / 4);
    this.basisTex = this._texture(gl.TEXTURE_2D_ARRAY, gl.NEAREST);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA32UI, mw, mh, this.layers, 0, gl.RGBA_INTEGER, gl.UNSIGNED_INT,
                  this._packBasis(new Uint8Array(blob, face.blob.box_basis.offset, this.n * mw * mh * 3), mw * mh));
    const float = gl.getExtension("EXT_color_buffer_float") !== null;
    this.code = float ? [1, 0] : [1 / 510, 0.5];
    this.motionTex = this._texture(gl.TEXTURE_2D, gl.LINEAR);
    gl.texStorage2D(gl.TEXTURE_2D, 1, float ? gl.RGBA16F : gl.RGBA8, mw, mh);
    this.fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, this.motionTex, 0);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.yScaled = new Float32Array(64);

    // pass 2: the mesh, textured with the box image at y = 0 plus the motion
    this.meanTex = this._texture(gl.TEXTURE_2D, gl.LINEAR);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB8, bw, bh, 0, gl.RGB, gl.UNSIGNED_BYTE,
                  new Uint8Array(blob, face.blob.box_mean.offset, bw * bh * 3));
    this.mesh = program(gl, MESH_VS, MESH_FS);
    this.meshU = uniforms(gl, this.mesh, ["u_mean", "u_motion", "u_code", "u_canvas", "u_box", "u_motion_size"]);
    this.refBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.refBuf);
    gl.bufferData(gl.ARRAY_BUFFER, Float32Array.from(face.mesh_ref.flat()), gl.STATIC_DRAW); // texture coordinates
    this.alphaBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.alphaBuf);
    gl.bufferData(gl.ARRAY_BUFFER, Float32Array.from({ length: this.vertices }, (_, i) => (i < face.n_landmarks ? 1 : 0)),
                  gl.STATIC_DRAW);
    this.posBuf = gl.createBuffer();
    this.indexBuf = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indexBuf);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, Uint16Array.from(face.triangles.flat()), gl.STATIC_DRAW);
    this.indexCount = face.triangles.length * 3;
  }

  _texture(target, filter) {
    const gl = this.gl;
    const tex = gl.createTexture();
    gl.bindTexture(target, tex);
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, filter);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, filter);
    gl.texParameteri(target, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(target, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    return tex;
  }

  // (n, pixels, 3) bytes -> layers of (pixels, 4 parameters) uint32 texels, r | g << 8 | b << 16 (128: zero)
  _packBasis(bytes, pixels) {
    const out = new Uint32Array(this.layers * pixels * 4).fill(128 | (128 << 8) | (128 << 16));
    for (let i = 0; i < this.n; i++) {
      const layer = i >> 2, slot = i & 3, src = i * pixels * 3;
      for (let p = 0; p < pixels; p++) {
        const s = src + 3 * p;
        out[(layer * pixels + p) * 4 + slot] = bytes[s] | (bytes[s + 1] << 8) | (bytes[s + 2] << 16);
      }
    }
    return out;
  }

  get loopFrames() { return this.poses.length; }

  // The loop's frame now (ms on performance.now()'s clock).
  loopFrameAt(tMs) { return loopFrame(tMs, this.poses.length, this.face.loop.fps); }

  // The mesh vertices of y at the mean pose (px): the first n_landmarks are the landmarks.
  meshOf(y) {
    const s = this.shape;
    s.set(this.origin);
    for (let i = 0; i < this.n; i++) {
      const b = this.meshBasis[i], yi = y[i];
      if (yi === 0) continue;
      for (let j = 0; j < s.length; j++) s[j] += yi * b[j];
    }
    return s;
  }

  // Vertical distance between the upper and the lower lip at the mean pose, px (the mean of the named points).
  mouthOpening(shape) {
    const { upper, lower } = this.face.mouth;
    if (!upper.length || !lower.length) return 0;
    const meanY = (idx) => idx.reduce((a, i) => a + shape[2 * i + 1], 0) / idx.length;
    return meanY(lower) - meanY(upper);
  }

  _quad(prog) {
    const gl = this.gl;
    gl.bindBuffer(gl.ARRAY_BUFFER, this.quadBuf);
    const loc = gl.getAttribLocation(prog, "a_pos");
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.disableVertexAttribArray(loc);
  }

  _attribute(prog, name, buf, size) {
    const gl = this.gl;
    const loc = gl.getAttribLocation(prog, name);
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
    return loc;
  }

  // Draw y over loop frame k (default: the loop's frame now); returns the mesh at the mean pose.
  draw(y, k = this.loopFrameAt(performance.now())) {
    const gl = this.gl;
    const shape = this.meshOf(y);
    const [[a, b, tx], [c, d, ty]] = this.poses[k];
    for (let j = 0; j < shape.length; j += 2) {
      this.placed[j] = a * shape[j] + b * shape[j + 1] + tx;
      this.placed[j + 1] = c * shape[j] + d * shape[j + 1] + ty;
    }
    this.shownLoop = k;

    // 1. the image of the motion
    const [mw, mh] = this.face.motion_size;
    gl.bindFramebuffer(gl.FRAMEBUFFER, this.fb);
    gl.viewport(0, 0, mw, mh);
    gl.disable(gl.BLEND);
    gl.useProgram(this.image);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.basisTex);
    gl.uniform1i(this.imageU.u_basis, 0);
    for (let i = 0; i < this.n; i++) this.yScaled[i] = y[i] * this.face.basis_scale[i];
    gl.uniform1fv(this.imageU.u_y, this.yScaled);
    gl.uniform1i(this.imageU.u_layers, this.layers);
    gl.uniform2f(this.imageU.u_code, ...this.code);
    this._quad(this.image);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);

    // the background frame
    gl.viewport(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight);
    gl.useProgram(this.bg);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.framesTex);
    gl.uniform1i(this.bgU.u_frames, 0);
    gl.uniform1f(this.bgU.u_layer, k);
    this._quad(this.bg);

    // 2. the mesh, feathered into it
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.useProgram(this.mesh);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.meanTex);
    gl.uniform1i(this.meshU.u_mean, 0);
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.motionTex);
    gl.uniform1i(this.meshU.u_motion, 1);
    gl.uniform2f(this.meshU.u_code, ...this.code);
    gl.uniform2f(this.meshU.u_motion_size, mw * this.face.motion_sub, mh * this.face.motion_sub);
    gl.uniform2f(this.meshU.u_canvas, this.face.canvas[0], this.face.canvas[1]);
    gl.uniform4f(this.meshU.u_box, ...this.face.box);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.posBuf);
    gl.bufferData(gl.ARRAY_BUFFER, this.placed, gl.DYNAMIC_DRAW);
    const locs = [this._attribute(this.mesh, "a_pos", this.posBuf, 2), this._attribute(this.mesh, "a_ref", this.refBuf, 2),
                  this._attribute(this.mesh, "a_alpha", this.alphaBuf, 1)];
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indexBuf);
    gl.drawElements(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_SHORT, 0);
    locs.forEach((loc) => gl.disableVertexAttribArray(loc));
    return shape;
  }
}
