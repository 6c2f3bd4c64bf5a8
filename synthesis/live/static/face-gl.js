// The AAM drawn with WebGL 2: the mesh of y (mesh_mean + y . mesh_basis) textured with the image of y
// (box_mean + y . box_basis, summed per pixel in the fragment shader) over the canvas frame, as
// synthesis.features.aam.AAM.render draws it in Python. The server sends y; the face is drawn here.

const MESH_VS = `#version 300 es
in vec2 a_pos;  // vertex on the canvas, px
in vec2 a_ref;  // the same vertex in the reference shape, px
uniform vec2 u_canvas;
uniform vec4 u_box;  // reference box x0, y0, width, height, px
out vec2 v_uv;
void main() {
  vec2 p = (a_pos + 0.5) / u_canvas;  // pixel centres at integer + 0.5, as in cv2.remap
  gl_Position = vec4(p.x * 2.0 - 1.0, 1.0 - p.y * 2.0, 0.0, 1.0);
  v_uv = (a_ref - u_box.xy + 0.5) / u_box.zw;
}`;

const MESH_FS = `#version 300 es
precision highp float;
precision highp sampler2DArray;
uniform sampler2DArray u_tex;  // layer 0: the mean box image; layer i + 1: parameter i's basis image
uniform float u_y[64];         // parameter i times its quantisation scale
uniform int u_n;
in vec2 v_uv;
out vec4 o;
void main() {
  vec3 c = texture(u_tex, vec3(v_uv, 0.0)).rgb * 255.0;
  for (int i = 0; i < 64; i++) {
    if (i >= u_n) break;
    c += u_y[i] * (texture(u_tex, vec3(v_uv, float(i + 1))).rgb * 255.0 - 128.0);
  }
  o = vec4(clamp(c / 255.0, 0.0, 1.0), 1.0);
}`;

const BG_VS = `#version 300 es
in vec2 a_pos;
out vec2 v_uv;
void main() { v_uv = vec2(a_pos.x * 0.5 + 0.5, 0.5 - a_pos.y * 0.5); gl_Position = vec4(a_pos, 0.0, 1.0); }`;

const BG_FS = `#version 300 es
precision highp float;
uniform sampler2D u_tex;
in vec2 v_uv;
out vec4 o;
void main() { o = vec4(texture(u_tex, v_uv).rgb, 1.0); }`;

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

export class FaceGL {
  constructor(canvas, face, blob) {
    const gl = canvas.getContext("webgl2", { antialias: false, preserveDrawingBuffer: true });
    if (!gl) throw new Error("this browser has no WebGL 2");
    this.gl = gl;
    this.face = face;
    const [w, h] = face.canvas;
    canvas.width = w;
    canvas.height = h;
    this.n = face.n_params;
    this.vertices = face.mesh_mean.length;
    this.meshMean = Float32Array.from(face.mesh_mean.flat());
    this.meshBasis = face.mesh_basis.map((row) => Float32Array.from(row));
    this.scale = Float32Array.from(face.basis_scale);
    this.shape = new Float32Array(this.vertices * 2);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);

    // background: the canvas frame (a real training frame; the mesh comes at its head pose)
    this.bg = program(gl, BG_VS, BG_FS);
    this.bgTex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.bgTex);
    const mf = face.blob.background;
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGB8, mf.shape[1], mf.shape[0], 0, gl.RGB, gl.UNSIGNED_BYTE,
                  new Uint8Array(blob, mf.offset, mf.shape[0] * mf.shape[1] * 3));
    this._filtering(gl.TEXTURE_2D);
    this.bgBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.bgBuf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([-1, -1, 1, -1, -1, 1, 1, 1]), gl.STATIC_DRAW);

    // the mesh: the reference box images as one texture array
    this.mesh = program(gl, MESH_VS, MESH_FS);
    const [bx, by, bw, bh] = face.box;
    this.tex = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGB8, bw, bh, this.n + 1, 0, gl.RGB, gl.UNSIGNED_BYTE, null);
    const layer = bw * bh * 3;
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, 0, bw, bh, 1, gl.RGB, gl.UNSIGNED_BYTE,
                     new Uint8Array(blob, face.blob.box_mean.offset, layer));
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, 1, bw, bh, this.n, gl.RGB, gl.UNSIGNED_BYTE,
                     new Uint8Array(blob, face.blob.box_basis.offset, layer * this.n));
    this._filtering(gl.TEXTURE_2D_ARRAY);
    this.refBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.refBuf);
    gl.bufferData(gl.ARRAY_BUFFER, Float32Array.from(face.mesh_ref.flat()), gl.STATIC_DRAW);  // texture coordinates
    this.posBuf = gl.createBuffer();
    this.indexBuf = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indexBuf);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, Uint16Array.from(face.triangles.flat()), gl.STATIC_DRAW);
    this.indexCount = face.triangles.length * 3;
    this.u = {
      canvas: gl.getUniformLocation(this.mesh, "u_canvas"), box: gl.getUniformLocation(this.mesh, "u_box"),
      y: gl.getUniformLocation(this.mesh, "u_y"), n: gl.getUniformLocation(this.mesh, "u_n"),
      tex: gl.getUniformLocation(this.mesh, "u_tex"), bgTex: gl.getUniformLocation(this.bg, "u_tex"),
    };
    this.yScaled = new Float32Array(64);
  }

  _filtering(target) {
    const gl = this.gl;
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(target, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(target, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
  }

  // The mesh vertices of y (canvas px): the first n_landmarks are the landmarks.
  meshOf(y) {
    const s = this.shape;
    s.set(this.meshMean);
    for (let i = 0; i < this.n; i++) {
      const b = this.meshBasis[i], yi = y[i];
      if (yi === 0) continue;
      for (let j = 0; j < s.length; j++) s[j] += yi * b[j];
    }
    return s;
  }

  // Vertical distance between the upper and the lower lip, px (the mean of the named points of each).
  mouthOpening(shape) {
    const { upper, lower } = this.face.mouth;
    if (!upper.length || !lower.length) return 0;
    const meanY = (idx) => idx.reduce((a, i) => a + shape[2 * i + 1], 0) / idx.length;
    return meanY(lower) - meanY(upper);
  }

  draw(y) {
    const gl = this.gl;
    const shape = this.meshOf(y);
    gl.viewport(0, 0, gl.drawingBufferWidth, gl.drawingBufferHeight);
    gl.useProgram(this.bg);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.bgTex);
    gl.uniform1i(this.u.bgTex, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.bgBuf);
    let loc = gl.getAttribLocation(this.bg, "a_pos");
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.disableVertexAttribArray(loc);

    gl.useProgram(this.mesh);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.tex);
    gl.uniform1i(this.u.tex, 0);
    gl.uniform2f(this.u.canvas, this.face.canvas[0], this.face.canvas[1]);
    gl.uniform4f(this.u.box, ...this.face.box);
    for (let i = 0; i < this.n; i++) this.yScaled[i] = y[i] * this.scale[i];
    gl.uniform1fv(this.u.y, this.yScaled);
    gl.uniform1i(this.u.n, this.n);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.posBuf);
    gl.bufferData(gl.ARRAY_BUFFER, shape, gl.DYNAMIC_DRAW);
    loc = gl.getAttribLocation(this.mesh, "a_pos");
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, this.refBuf);
    const ref = gl.getAttribLocation(this.mesh, "a_ref");
    gl.enableVertexAttribArray(ref);
    gl.vertexAttribPointer(ref, 2, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indexBuf);
    gl.drawElements(gl.TRIANGLES, this.indexCount, gl.UNSIGNED_SHORT, 0);
    gl.disableVertexAttribArray(loc);
    gl.disableVertexAttribArray(ref);
    return shape;
  }
}
