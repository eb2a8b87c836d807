// palplan replay: the cell, the robot and the boxes moving as in the trajectory (three.js).
import * as THREE from 'three';

const data = JSON.parse(document.getElementById('palplan-data').textContent);
const errors = window.palplanErrors || [];

const view = document.getElementById('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xeef1f5);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 50);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(2, -1.5, 4);
scene.add(sun);
const grid = new THREE.GridHelper(4, 40, 0x99a0aa, 0xccd0d6);
grid.rotation.x = Math.PI / 2;
scene.add(grid);

function matrix(rowMajor) {
  const m = new THREE.Matrix4();
  m.set(...rowMajor);
  return m;
}

function primitiveMesh(kind, size, color) {
  let geometry;
  if (kind === 'box') geometry = new THREE.BoxGeometry(size[0], size[1], size[2]);
  else if (kind === 'cylinder') {
    geometry = new THREE.CylinderGeometry(size[0], size[0], size[2], 32);
    geometry.rotateX(Math.PI / 2); // three.js cylinders stand on y; URDF and the cell's on z
  } else geometry = new THREE.SphereGeometry(size[0], 24, 16);
  return new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({ color, roughness: 0.6, metalness: 0.1 }));
}

for (const o of data.obstacles) {
  const mesh = primitiveMesh(o.shape, o.size, o.name === data.pallet ? 0xb78c59 : 0x8d9399);
  mesh.position.set(...o.center);
  scene.add(mesh);
}

// robot: one group per link, placed by forward kinematics of the joint chain every frame
const links = {};
for (const [name, prims] of Object.entries(data.links)) {
  const group = new THREE.Group();
  group.matrixAutoUpdate = false;
  for (const p of prims) {
    const mesh = primitiveMesh(p.kind, p.size, name === 'gripper' ? 0x9a9aa6 : 0xf57800);
    mesh.matrixAutoUpdate = false;
    mesh.matrix.copy(matrix(p.origin));
    group.add(mesh);
  }
  scene.add(group);
  links[name] = group;
}

const boxes = [];
for (let i = 0; i < data.box_count; i++) {
  const mesh = primitiveMesh('box', data.box_size, 0x0b4f9c);
  mesh.matrixAutoUpdate = false;
  mesh.visible = false;
  scene.add(mesh);
  boxes.push(mesh);
}

const pathGeometry = new THREE.BufferGeometry();
pathGeometry.setAttribute('position', new THREE.Float32BufferAttribute(data.tool_path.flat(), 3));
scene.add(new THREE.Line(pathGeometry, new THREE.LineBasicMaterial({ color: 0x22aa55 })));

const root = matrix(data.root);
function linkPoses(q) {
  const poses = { [data.root_link]: root.clone() };
  for (const j of data.joints) {
    const m = poses[j.parent].clone().multiply(matrix(j.origin));
    if (j.index >= 0) m.multiply(new THREE.Matrix4().makeRotationAxis(new THREE.Vector3(...j.axis), q[j.index]));
    poses[j.child] = m;
  }
  return poses;
}

function configurationAt(t) {
  const k = Math.max(0, Math.min(data.q.length - 1, t / data.frame_period));
  const lo = Math.floor(k), hi = Math.min(data.q.length - 1, lo + 1), f = k - lo;
  return data.q[lo].map((v, i) => v + (data.q[hi][i] - v) * f);
}

function lastAtOrBefore(list, t, key) {
  let found = null;
  for (const item of list) { if (item[key] <= t + 1e-9) found = item; else break; }
  return found;
}

let current = 0;
function show(t) {
  current = Math.max(0, Math.min(data.duration, t));
  const poses = linkPoses(configurationAt(current));
  for (const [name, group] of Object.entries(links)) if (poses[name]) group.matrix.copy(poses[name]);
  boxes.forEach((b) => { b.visible = false; });
  const snapshot = lastAtOrBefore(data.boxes, current, 't');
  if (snapshot) for (const b of snapshot.boxes) {
    const pose = matrix(b.pose);
    boxes[b.index].matrix.copy(b.frame === 'world' ? pose : poses[b.frame].clone().multiply(pose));
    boxes[b.index].visible = true;
  }
  const segment = data.segments.find((s) => s.start <= current + 1e-9 && current <= s.end + 1e-9);
  const event = lastAtOrBefore(data.events, current, 't');
  document.getElementById('time').textContent = current.toFixed(3) + ' s / ' + data.duration.toFixed(3) + ' s';
  document.getElementById('segment').textContent = segment ? segment.kind + (segment.box >= 0 ? ', box ' + (segment.box + 1) : '') : '-';
  document.getElementById('event').textContent = !event ? '-'
    : (event.text ? event.text : event.kind + ' box ' + (event.box + 1)) + ' at ' + event.t.toFixed(3) + ' s';
  slider.value = String(current);
  renderer.render(scene, camera);
  return poses;
}

// camera: drag to orbit, wheel to zoom (about the cell's centre)
const target = new THREE.Vector3(...data.view_target);
let azimuth = -2.3, elevation = 0.6, distance = 3.0;
function placeCamera() {
  camera.position.set(target.x + distance * Math.cos(elevation) * Math.cos(azimuth),
    target.y + distance * Math.cos(elevation) * Math.sin(azimuth), target.z + distance * Math.sin(elevation));
  camera.lookAt(target);
}
let drag = null;
renderer.domElement.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY]; });
window.addEventListener('pointerup', () => { drag = null; });
window.addEventListener('pointermove', (e) => {
  if (!drag) return;
  azimuth -= (e.clientX - drag[0]) * 0.01;
  elevation = Math.max(-0.2, Math.min(1.5, elevation + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY];
  placeCamera(); show(current);
});
renderer.domElement.addEventListener('wheel', (e) => {
  distance = Math.max(0.8, Math.min(10, distance * (e.deltaY > 0 ? 1.1 : 0.9)));
  placeCamera(); show(current); e.preventDefault();
}, { passive: false });

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  show(current);
}
window.addEventListener('resize', resize);

const slider = document.getElementById('slider');
slider.max = String(data.duration);
slider.step = String(data.frame_period);
slider.addEventListener('input', () => { playing = false; button.textContent = 'Play'; show(parseFloat(slider.value)); });
const button = document.getElementById('play');
const speed = document.getElementById('speed');
let playing = false, last = null;
button.addEventListener('click', () => {
  playing = !playing; last = null; button.textContent = playing ? 'Pause' : 'Play';
  if (playing && current >= data.duration) show(0);
});
function tick(now) {
  if (playing) {
    if (last !== null) show(current + (now - last) / 1000 * parseFloat(speed.value));
    if (current >= data.duration) { playing = false; button.textContent = 'Play'; }
    last = now;
  }
  requestAnimationFrame(tick);
}

placeCamera();
const hash = new URLSearchParams(location.hash.slice(1));
resize();
show(hash.has('t') ? parseFloat(hash.get('t')) : 0);
requestAnimationFrame(tick);

// #selftest: what the browser tests read back from the page
if (hash.has('selftest')) {
  const tcp = (poses) => new THREE.Vector3().setFromMatrixPosition(poses[data.tool_frame]).toArray();
  const atStart = tcp(show(0));
  slider.value = String(data.duration / 2);
  slider.dispatchEvent(new Event('input'));
  const atMiddle = tcp(linkPoses(configurationAt(current)));
  const resources = performance.getEntriesByType('resource').map((r) => r.name);
  const result = { errors, atStart, atMiddle, sliderTime: current, resources,
    segment: document.getElementById('segment').textContent, event: document.getElementById('event').textContent,
    webgl: !!renderer.getContext() };
  const out = document.createElement('pre');
  out.id = 'selftest-result';
  out.textContent = JSON.stringify(result);
  document.body.appendChild(out);
}
