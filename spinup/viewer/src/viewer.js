// The report's 3D viewer: one per character section (`.viewer[data-viewer]`), showing the animated GLB of
// each motion. Bundled by esbuild into one classic script, because a page opened from file:// may not
// load ES modules, and fed the GLBs by <script> files (window.SPINUP_GLB[key] = base64), because it may
// not fetch() files either. Nothing is requested from outside the report's folder.
import {
  AnimationMixer, Box3, Color, Group, LinearSRGBColorSpace, MeshBasicMaterial, PerspectiveCamera, Scene, WebGLRenderer,
} from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const SLIDER_STEPS = 1000;

function decode(b64) {
  const s = atob(b64);
  const bytes = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) bytes[i] = s.charCodeAt(i);
  return bytes.buffer;
}

function addScript(src) {
  return new Promise((resolve, reject) => {
    const tag = document.createElement("script");
    tag.src = src;
    tag.onload = resolve;
    tag.onerror = () => reject(new Error(`cannot load ${src}`));
    document.head.appendChild(tag);
  });
}

function parse(loader, buffer) {
  return new Promise((resolve, reject) => loader.parse(buffer, "", resolve, reject));
}

// The mesh's colours are the drawing's, baked per vertex; unlit, they look as the pipeline's own
// unstylised render does (and as the drawing), instead of darkened by a light the pipeline never had.
function unlit(root) {
  root.traverse((o) => {
    if (!o.isMesh) return;
    o.material = new MeshBasicMaterial({ vertexColors: !!o.geometry.attributes.color, side: o.material.side });
    o.frustumCulled = false; // the bind pose's bounds say nothing of a raised arm
  });
}

class Viewer {
  constructor(el) {
    this.el = el;
    this.spec = JSON.parse(el.dataset.viewer);
    this.canvas = el.querySelector("canvas");
    this.button = el.querySelector("button.play");
    this.slider = el.querySelector("input.time");
    this.picker = el.querySelector("select.motion");
    this.clock = el.querySelector(".clock");
    this.motions = [];
    this.current = 0;
    this.time = 0;
    this.playing = true;
    this.visible = true;
    this.frames = 0; // frames drawn, for the tests
  }

  async start() {
    this.renderer = new WebGLRenderer({ canvas: this.canvas, antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(1); // the same pixels on every screen: screenshots compare
    this.renderer.setSize(this.canvas.width, this.canvas.height, false);
    // "srgb": the vertex colours hold the drawing's sRGB values where glTF expects linear ones; shown as
    // they are, they are the drawing's colours (converted from linear, they would come out too light)
    const raw = this.spec.colours === "srgb";
    if (raw) this.renderer.outputColorSpace = LinearSRGBColorSpace;
    this.scene = new Scene();
    const grey = 0xee / 0xff; // the background, #eeeeee on screen either way
    this.scene.background = raw ? new Color().setRGB(grey, grey, grey, LinearSRGBColorSpace) : new Color(0xeeeeee);
    this.camera = new PerspectiveCamera(30, this.canvas.width / this.canvas.height, 0.01, 1000);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.addEventListener("change", () => this.draw());
    this.loader = new GLTFLoader();
    this.loading = [];
    await this.model(0);
    this.frame();
    this.button.addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    this.slider.addEventListener("input", () => {
      this.pause();
      this.seek((this.slider.value / SLIDER_STEPS) * this.motions[this.current].duration);
    });
    this.picker.addEventListener("change", () => this.select(this.picker.selectedIndex).catch((e) => fail(this.el, e)));
    new IntersectionObserver((seen) => (this.visible = seen[0].isIntersecting)).observe(this.canvas);
    await this.select(0);
    this.el.dataset.state = "ready";
    let last = null;
    const tick = (now) => {
      const dt = last === null ? 0 : (now - last) / 1000;
      last = now;
      if (this.playing) this.seek(this.time + dt);
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  // The i-th motion's model: its script added to the page on first use (scripts load from file://,
  // fetch() does not), its bytes parsed, and the base64 text let go.
  model(i) {
    if (!this.loading[i]) {
      this.loading[i] = (async () => {
        const m = this.spec.models[i];
        if (!(window.SPINUP_GLB || {})[m.glb]) await addScript(m.script);
        const b64 = (window.SPINUP_GLB || {})[m.glb];
        if (!b64) throw new Error(`${m.script} does not hold the model of ${m.motion}`);
        delete window.SPINUP_GLB[m.glb];
        const gltf = await parse(this.loader, decode(b64));
        unlit(gltf.scene);
        const mixer = new AnimationMixer(gltf.scene);
        const clip = gltf.animations[0];
        if (clip) mixer.clipAction(clip).play();
        const root = new Group();
        root.add(gltf.scene);
        if (this.spec.up === "-z") root.rotation.x = Math.PI / 2; // its up (-z) to the viewer's (+y), its front to +z
        root.visible = false;
        this.scene.add(root);
        return (this.motions[i] = { name: m.motion, root, mixer, duration: clip ? clip.duration : 0 });
      })();
    }
    return this.loading[i];
  }

  // Frame the camera on the first motion's whole clip (sampled), from the front: the drawing's view.
  frame() {
    const box = new Box3();
    for (const m of this.motions.slice(0, 1)) {
      for (let i = 0; i <= 8; i++) {
        m.mixer.setTime((i / 8) * m.duration);
        m.root.updateMatrixWorld(true);
        box.expandByObject(m.root, true);
      }
      m.mixer.setTime(0);
    }
    const center = box.getCenter(box.min.clone());
    const size = box.getSize(box.max.clone());
    const fov = (this.camera.fov * Math.PI) / 180;
    const fit = Math.max(size.y, size.x / this.camera.aspect) * 0.6 / Math.tan(fov / 2);
    this.camera.position.set(center.x, center.y, center.z + size.z / 2 + fit);
    this.camera.near = fit / 100;
    this.camera.far = fit * 100;
    this.camera.updateProjectionMatrix();
    this.controls.target.copy(center);
    this.controls.update();
  }

  async select(index) {
    this.picker.disabled = true;
    try {
      await this.model(index);
    } finally {
      this.picker.disabled = false;
    }
    this.current = index;
    this.picker.selectedIndex = index;
    this.motions.forEach((m, i) => m && (m.root.visible = i === index));
    for (const clip of this.el.querySelectorAll("[data-motion]")) {
      const on = clip.dataset.motion === this.motions[index].name;
      clip.hidden = !on;
      const video = clip.querySelector("video");
      if (video && on) video.play().catch(() => {}); // muted: allowed to autoplay
      else if (video) video.pause();
    }
    this.seek(this.time);
  }

  seek(t) {
    const m = this.motions[this.current];
    this.time = m.duration > 0 ? t % m.duration : 0;
    m.mixer.setTime(this.time);
    this.slider.value = m.duration > 0 ? Math.round((this.time / m.duration) * SLIDER_STEPS) : 0;
    this.clock.textContent = `${this.time.toFixed(2)} / ${m.duration.toFixed(2)} s`;
    this.draw();
  }

  play() {
    this.playing = true;
    this.button.textContent = "pause";
  }

  pause() {
    this.playing = false;
    this.button.textContent = "play";
  }

  draw() {
    if (!this.visible && this.playing) return; // off screen: keep the time, skip the pixels
    this.renderer.render(this.scene, this.camera);
    this.frames += 1;
  }

  state() {
    const m = this.motions[this.current];
    return { motion: m ? m.name : null, playing: this.playing, time: this.time, duration: m ? m.duration : 0,
             frames: this.frames, state: this.el.dataset.state };
  }
}

function fail(el, err) {
  el.dataset.state = "error";
  const note = el.querySelector(".stage figcaption");
  if (note) note.textContent = `The 3D view could not start: ${err && err.message ? err.message : err}`;
}

// Each viewer starts (loads its first model, takes a WebGL context) when it first comes near the
// screen: a page of many characters does not parse every one of them up front.
function startAll() {
  window.spinupViewers = [];
  const near = new IntersectionObserver((entries) => {
    for (const e of entries) {
      if (!e.isIntersecting) continue;
      near.unobserve(e.target);
      const v = window.spinupViewers.find((x) => x.el === e.target);
      v.el.dataset.state = "loading";
      v.start().catch((err) => fail(v.el, err));
    }
  }, { rootMargin: "200px" });
  for (const el of document.querySelectorAll(".viewer[data-viewer]")) {
    window.spinupViewers.push(new Viewer(el));
    el.dataset.state = "idle";
    near.observe(el);
  }
}

if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", startAll);
else startAll();
