// The sgnn-infer mesh viewer: one GLB (embedded by `sgnn-infer view` as base64 in GLB_BASE64),
// drawn with three.js, orbit controls, and colourings from the mesh's own attributes:
// `surface` (COLOR_0 if present — the scan's colour, and the radio button then reads
// "colour" — else a neutral grey), `observed` (the _OBSERVED attribute:
// blue where the scan observed, orange where the model completed) and `confidence` (the
// _CONFIDENCE attribute on a dark-to-yellow ramp). The page reports what it loaded in #status
// and in document.body.dataset.viewer (JSON), for people and for tests (`chromium --dump-dom`).
// `#colour=observed` (or surface, confidence) in the URL picks the colouring at load.
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { MeshoptDecoder } from 'three/addons/libs/meshopt_decoder.module.js';

const status = document.getElementById('status');
const report = (text, data) => {
  status.textContent = text;
  document.body.dataset.viewer = JSON.stringify(data);
};

const OBSERVED = [0.33, 0.55, 0.85];
const COMPLETED = [0.95, 0.55, 0.2];
const GREY = [0.72, 0.72, 0.7];

function ramp(t) {
  // Dark blue (0) → teal → yellow (1).
  const c = Math.min(1, Math.max(0, t));
  return [0.15 + 0.8 * c * c, 0.1 + 0.8 * c, 0.45 - 0.35 * c];
}

function colours(geometry, mode) {
  const n = geometry.attributes.position.count;
  const out = new Float32Array(3 * n);
  const own = geometry.attributes.color;
  const observed = geometry.attributes._observed;
  const confidence = geometry.attributes._confidence;
  for (let i = 0; i < n; i++) {
    let c = GREY;
    if (mode === 'surface' && own) c = [own.getX(i), own.getY(i), own.getZ(i)];
    if (mode === 'observed' && observed) c = observed.getX(i) > 0.5 ? OBSERVED : COMPLETED;
    if (mode === 'confidence' && confidence) c = ramp(confidence.getX(i));
    out.set(c, 3 * i);
  }
  return out;
}

try {
  const bytes = Uint8Array.from(atob(GLB_BASE64), (c) => c.charCodeAt(0));
  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  renderer.setSize(window.innerWidth, window.innerHeight);
  renderer.setClearColor(0x20232a);
  document.body.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1, 2, 1.5);
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(50, window.innerWidth / window.innerHeight, 0.01, 1000);
  const controls = new OrbitControls(camera, renderer.domElement);
  const loader = new GLTFLoader();
  loader.setMeshoptDecoder(MeshoptDecoder);
  loader.parse(
    bytes.buffer,
    '',
    (gltf) => {
      const meshes = [];
      gltf.scene.traverse((o) => o.isMesh && meshes.push(o));
      let vertices = 0;
      let triangles = 0;
      const has = { surface: true, observed: true, confidence: true };
      for (const m of meshes) {
        const g = m.geometry;
        vertices += g.attributes.position.count;
        triangles += (g.index ? g.index.count : g.attributes.position.count) / 3;
        has.observed &&= !!g.attributes._observed;
        has.confidence &&= !!g.attributes._confidence;
        m.material = new THREE.MeshStandardMaterial({ vertexColors: true, side: THREE.DoubleSide, roughness: 0.85 });
      }
      scene.add(gltf.scene);
      // Remember each mesh's own COLOR_0 (or none) before any colouring replaces it.
      for (const m of meshes) {
        const g = m.geometry;
        m.userData.ownColour = g.attributes.color ? g.attributes.color.clone() : null;
        if (!g.attributes.color) g.setAttribute('color', new THREE.BufferAttribute(new Float32Array(3 * g.attributes.position.count), 3));
      }
      const apply = (mode) => {
        for (const m of meshes) {
          const g = m.geometry.clone();
          if (m.userData.ownColour) g.setAttribute('color', m.userData.ownColour);
          else g.deleteAttribute('color');
          m.geometry.setAttribute('color', new THREE.BufferAttribute(colours(g, mode), 3));
        }
      };
      // The first colouring shows the mesh's own COLOR_0: the scan's colour, if it has one.
      if (meshes.some((m) => m.userData.ownColour)) {
        const label = document.querySelector('input[name=colour][value=surface] + span');
        if (label) label.textContent = ' colour';
      }
      const modes = Object.keys(has).filter((k) => has[k]);
      const wanted = new URLSearchParams(location.hash.slice(1)).get('colour');
      let mode = modes.includes(wanted) ? wanted : 'surface';
      for (const input of document.querySelectorAll('input[name=colour]')) {
        input.disabled = !has[input.value];
        input.checked = input.value === mode;
        input.addEventListener('change', () => {
          mode = input.value;
          apply(mode);
        });
      }
      apply(mode);
      // Frame the mesh: look at its centre from above and to the side.
      const box = new THREE.Box3().setFromObject(gltf.scene);
      const centre = box.getCenter(new THREE.Vector3());
      const size = box.getSize(new THREE.Vector3()).length() || 1;
      camera.position.copy(centre).add(new THREE.Vector3(0.55 * size, 0.6 * size, 0.7 * size));
      camera.near = size / 1000;
      camera.far = size * 20;
      camera.updateProjectionMatrix();
      controls.target.copy(centre);
      controls.update();
      const draw = () => renderer.render(scene, camera);
      controls.addEventListener('change', draw);
      window.addEventListener('resize', () => {
        camera.aspect = window.innerWidth / window.innerHeight;
        camera.updateProjectionMatrix();
        renderer.setSize(window.innerWidth, window.innerHeight);
        draw();
      });
      draw();
      report(`loaded ${vertices} vertices, ${triangles} triangles; colouring: ${mode}`, {
        loaded: true,
        vertices,
        triangles,
        modes,
        mode,
      });
    },
    (error) => report(`error: ${error.message ?? error}`, { loaded: false, error: String(error.message ?? error) }),
  );
} catch (error) {
  report(`error: ${error.message ?? error}`, { loaded: false, error: String(error.message ?? error) });
}
