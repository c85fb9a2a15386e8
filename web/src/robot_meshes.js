// The robot's visual geometry in the 3-D view: per link the visual elements of /api/model (meshes
// through three.js's own STL, COLLADA and OBJ loaders, fetched from the server's /api/meshes/<id>;
// boxes, spheres, cylinders, capsules), posed from the state frames' link poses; and a ghost of
// the same geometry at another configuration (the commanded robot). A link whose visual meshes
// cannot be had (file missing on the server, unknown package, unsupported format) is drawn from its
// collision meshes instead. Loaded meshes are kept per model (a model reload after a stack edit
// loads nothing again); nothing is created per frame.

import * as THREE from 'three';
import { STLLoader } from 'three/addons/loaders/STLLoader.js';
import { ColladaLoader } from 'three/addons/loaders/ColladaLoader.js';
import { OBJLoader } from 'three/addons/loaders/OBJLoader.js';

const DEFAULT_COLOR = 0xb8c2cc;
const GHOST_COLOR = 0x8fdcff;
const Z_TO_Y = new THREE.Quaternion().setFromAxisAngle(new THREE.Vector3(1, 0, 0), Math.PI / 2); // three's cylinders lie along y

export class RobotMeshes {
  /** base: the page's base path (for api/meshes/...); onChange: something became visible;
   *  onNote(text, cls): a line for the events list (a mesh that failed to load). */
  constructor(scene, base, { onChange = () => {}, onNote = () => {} } = {}) {
    this.scene = scene;
    this.base = base;
    this.onChange = onChange;
    this.onNote = onNote;
    this.root = new THREE.Group();
    this.root.name = 'robot-visuals';
    this.ghostRoot = new THREE.Group();
    this.ghostRoot.name = 'robot-ghost';
    this.ghostRoot.visible = false;
    this.ghostRoot.renderOrder = 2;
    scene.add(this.root, this.ghostRoot);
    this.ghostMaterial = new THREE.MeshBasicMaterial({ color: GHOST_COLOR, transparent: true, opacity: 0.22, depthWrite: false });
    this.lights = null;
    this.key = null;
    this.templates = new Map(); // url -> Promise of {object, geometries, materials} (this model's)
    this.links = []; // per link: {solid: Group, ghost: Group}
    this.visible = true;
    this.ghostShown = false;
    this.counts = { elements: 0, loaded: 0, pending: 0, failed: 0, fallbackLinks: 0 };
    this.loaders = { stl: new STLLoader(), dae: new ColladaLoader(), obj: new OBJLoader() };
  }

  /** Builds the links' geometry when the model's geometry changed (not on a stack or pair edit). */
  setModel(model) {
    const key = JSON.stringify([model.robot, model.links.map((l) => [l.name, l.visuals ?? null, l.collision_meshes ?? null])]);
    if (key === this.key) return;
    this.key = key;
    this.clear();
    const counts = this.counts;
    let any = false;
    for (const l of model.links) {
      const solid = new THREE.Group(), ghost = new THREE.Group();
      solid.name = ghost.name = l.name;
      solid.matrixAutoUpdate = ghost.matrixAutoUpdate = true;
      let elements = l.visuals || [];
      const usable = elements.filter((e) => e.type !== 'mesh' || e.url);
      if (elements.length && !usable.length && (l.collision_meshes || []).some((e) => e.url)) {
        elements = l.collision_meshes.filter((e) => e.url);
        counts.fallbackLinks++;
      } else elements = usable;
      for (const e of elements) {
        counts.elements++;
        any = true;
        const holder = new THREE.Object3D(), ghostHolder = new THREE.Object3D();
        for (const h of [holder, ghostHolder]) {
          h.position.set(e.origin[0], e.origin[1], e.origin[2]);
          h.quaternion.set(e.origin[3], e.origin[4], e.origin[5], e.origin[6]);
          if (e.scale) h.scale.set(e.scale[0], e.scale[1], e.scale[2]);
        }
        solid.add(holder);
        ghost.add(ghostHolder);
        if (e.type === 'mesh') this.addMesh(e, holder, ghostHolder);
        else {
          const geometry = primitive(e);
          this.owned.push(geometry);
          const material = this.material(e.color);
          const q = e.type === 'cylinder' || e.type === 'capsule' ? Z_TO_Y : null;
          const mesh = new THREE.Mesh(geometry, material), gm = new THREE.Mesh(geometry, this.ghostMaterial);
          if (q) { mesh.quaternion.copy(q); gm.quaternion.copy(q); }
          holder.add(mesh);
          ghostHolder.add(gm);
          counts.loaded++;
        }
      }
      this.root.add(solid);
      this.ghostRoot.add(ghost);
      this.links.push({ solid, ghost });
    }
    if (any && !this.lights) {
      // Only the meshes' materials are lit by these (the batched capsules light themselves).
      const hemi = new THREE.HemisphereLight(0xdde8ff, 0x202830, 2.0);
      hemi.position.set(0, 0, 1);
      const sun = new THREE.DirectionalLight(0xffffff, 1.6);
      sun.position.set(2, -3, 5);
      this.lights = [hemi, sun];
      this.scene.add(hemi, sun);
    }
    if (counts.fallbackLinks) this.onNote(`${counts.fallbackLinks} link${counts.fallbackLinks > 1 ? 's' : ''} drawn from collision meshes (visual meshes not available on the server)`, 'warn');
    this.onChange();
  }

  /** True when the robot has visual geometry to draw. */
  hasGeometry() { return this.counts.elements > 0; }

  material(color) {
    const m = new THREE.MeshLambertMaterial({ color: color ? new THREE.Color().setRGB(color[0], color[1], color[2], THREE.SRGBColorSpace) : DEFAULT_COLOR });
    if (color && color[3] < 1) { m.transparent = true; m.opacity = color[3]; }
    this.ownedMaterials.push(m);
    return m;
  }

  addMesh(e, holder, ghostHolder) {
    const counts = this.counts;
    counts.pending++;
    let t = this.templates.get(e.url);
    if (!t) {
      t = this.load(e);
      this.templates.set(e.url, t);
    }
    const key = this.key;
    t.then((tpl) => {
      if (key !== this.key) return; // another model meanwhile
      counts.pending--;
      counts.loaded++;
      const solid = tpl.isBufferGeometry ? new THREE.Mesh(tpl, this.material(e.color)) : tpl.clone(true);
      if (!tpl.isBufferGeometry && e.color && e.format !== 'dae') {
        const m = this.material(e.color);
        solid.traverse((o) => { if (o.isMesh) o.material = m; });
      }
      const ghost = tpl.isBufferGeometry ? new THREE.Mesh(tpl, this.ghostMaterial) : tpl.clone(true);
      if (!tpl.isBufferGeometry) ghost.traverse((o) => { if (o.isMesh) o.material = this.ghostMaterial; });
      holder.add(solid);
      ghostHolder.add(ghost);
      this.onChange();
    }, (err) => {
      if (key !== this.key) return;
      counts.pending--;
      counts.failed++;
      this.onNote(`visual mesh ${e.uri} (${e.url}) did not load: ${err.message || err}`, 'bad');
      this.onChange();
    });
  }

  async load(e) {
    const url = `${this.base}${e.url}`;
    if (e.format === 'stl') {
      const g = await this.loaders.stl.loadAsync(url);
      if (!g.attributes.normal) g.computeVertexNormals();
      this.owned.push(g);
      return g;
    }
    let object;
    if (e.format === 'dae') {
      const collada = await this.loaders.dae.loadAsync(url);
      object = collada.scene;
      // ROS meshes are z-up whatever their <up_axis> says (as RViz and capstack's core read them):
      // undo the loader's turn to y-up, keep its <unit> scale.
      object.rotation.set(0, 0, 0);
    } else if (e.format === 'obj') {
      object = await this.loaders.obj.loadAsync(url);
      const m = this.material(null);
      object.traverse((o) => { if (o.isMesh) o.material = m; });
    } else throw new Error(`unsupported format ${e.format}`);
    object.updateMatrixWorld(true);
    object.traverse((o) => {
      if (o.geometry) this.owned.push(o.geometry);
      if (o.material) for (const m of [].concat(o.material)) this.ownedMaterials.push(m);
    });
    return object;
  }

  clear() {
    for (const l of this.links) { this.root.remove(l.solid); this.ghostRoot.remove(l.ghost); }
    for (const g of this.owned || []) g.dispose();
    for (const m of this.ownedMaterials || []) m.dispose();
    this.owned = [];
    this.ownedMaterials = [];
    this.templates = new Map();
    this.links = [];
    this.counts = { elements: 0, loaded: 0, pending: 0, failed: 0, fallbackLinks: 0 };
  }

  /** The solid robot at the state frame's link poses ([x, y, z, qx, qy, qz, qw] per link). */
  pose(poses) { placeAll(this.links, 'solid', poses); }

  /** The ghost at the given link poses, or hidden (null). */
  poseGhost(poses) {
    const show = !!poses && this.visible;
    if (this.ghostRoot.visible !== show) this.ghostRoot.visible = show;
    this.ghostShown = show;
    if (show) placeAll(this.links, 'ghost', poses);
  }

  setVisible(on) {
    this.visible = on;
    this.root.visible = on;
    if (!on) this.ghostRoot.visible = false;
    this.onChange();
  }

  /** What is drawn (for the test hook): meshes and their vertices, per root. */
  stats() {
    const count = (root) => {
      let meshes = 0, vertices = 0, triangles = 0;
      root.traverse((o) => {
        if (!o.isMesh) return;
        meshes++;
        const pos = o.geometry.attributes.position;
        vertices += pos.count;
        triangles += (o.geometry.index ? o.geometry.index.count : pos.count) / 3;
      });
      return { meshes, vertices, triangles };
    };
    return { ...this.counts, visible: this.root.visible, ghostVisible: this.ghostRoot.visible, solid: count(this.root), ghost: count(this.ghostRoot) };
  }
}

function placeAll(links, which, poses) {
  const n = Math.min(links.length, poses.length);
  for (let i = 0; i < n; i++) {
    const g = links[i][which], p = poses[i];
    g.position.set(p[0], p[1], p[2]);
    g.quaternion.set(p[3], p[4], p[5], p[6]);
  }
}

function primitive(e) {
  switch (e.type) {
    case 'box': return new THREE.BoxGeometry(e.size[0], e.size[1], e.size[2]);
    case 'sphere': return new THREE.SphereGeometry(e.radius, 20, 12);
    case 'cylinder': return new THREE.CylinderGeometry(e.radius, e.radius, e.length, 20);
    case 'capsule': return new THREE.CapsuleGeometry(e.radius, e.length, 6, 16);
    default: return new THREE.BufferGeometry();
  }
}
