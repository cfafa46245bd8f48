// The 3D view: the readings raw and calibrated as point clouds, in units of the fitted
// field, and the unit sphere of directions with the missing regions marked in red.
// Drawn on demand (a change of view or data), so an idle page costs nothing.

import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import type { MissingDirection } from './protocol';

/** At most this many points per cloud are drawn; more add nothing a person can see. */
const MAX_POINTS = 40_000;

export interface CloudData {
  raw: Float32Array;
  calibrated: Float32Array;
  /** The field the calibrated readings have, to scale both clouds to about 1. */
  field: number;
  missing: MissingDirection[];
}

export class CloudView {
  private renderer: THREE.WebGLRenderer | null = null;
  private scene = new THREE.Scene();
  private camera = new THREE.PerspectiveCamera(40, 1, 0.01, 100);
  private controls: OrbitControls | null = null;
  private layers: Record<'raw' | 'calibrated' | 'sphere', THREE.Group> = {
    raw: new THREE.Group(),
    calibrated: new THREE.Group(),
    sphere: new THREE.Group(),
  };
  private frame = 0;
  /** Once the user turns or zooms, new data (live mode) keep the view.  */
  private turned = false;
  private resize: ResizeObserver;

  constructor(private host: HTMLElement) {
    host.classList.add('view3d');
    try {
      this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
    } catch {
      host.textContent = 'This browser cannot draw 3D (WebGL): the numbers above still hold.';
    }
    this.camera.position.set(2.2, 1.6, 2.6);
    this.camera.up.set(0, 0, 1);
    this.scene.background = new THREE.Color(0xfafafa);
    for (const group of Object.values(this.layers)) this.scene.add(group);
    this.scene.add(axes());
    if (this.renderer) {
      this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio));
      host.appendChild(this.renderer.domElement);
      this.controls = new OrbitControls(this.camera, this.renderer.domElement);
      this.controls.addEventListener('change', () => this.draw());
      this.controls.addEventListener('start', () => (this.turned = true));
      host.appendChild(this.toggles());
    }
    this.resize = new ResizeObserver(() => this.fit());
    this.resize.observe(host);
  }

  private toggles(): HTMLElement {
    const bar = document.createElement('div');
    bar.className = 'toggles';
    const names: [keyof CloudView['layers'], string][] = [
      ['raw', 'raw'],
      ['calibrated', 'calibrated'],
      ['sphere', 'coverage sphere'],
    ];
    for (const [layer, text] of names) {
      const label = document.createElement('label');
      const box = document.createElement('input');
      box.type = 'checkbox';
      box.checked = true;
      box.onchange = () => {
        this.layers[layer].visible = box.checked;
        this.draw();
      };
      label.append(box, ` ${text}`);
      label.className = `swatch-${layer}`;
      bar.appendChild(label);
    }
    return bar;
  }

  set(data: CloudData): void {
    const scale = data.field > 0 ? 1 / data.field : 1;
    replace(this.layers.raw, cloud(data.raw, scale, 0xe07020));
    replace(this.layers.calibrated, cloud(data.calibrated, scale, 0x2060d0));
    replace(this.layers.sphere, sphere(data.missing));
    // Frame everything shown: the raw cloud may sit far off the origin (its offset).
    const [centre, half] = bounds([data.raw, data.calibrated], scale);
    if (!this.turned) {
      this.controls?.target.copy(centre);
      this.camera.position.copy(centre.clone().add(new THREE.Vector3(0.62, 0.45, 0.64).multiplyScalar(half * 3.2)));
      this.camera.far = half * 40;
      this.camera.updateProjectionMatrix();
      this.controls?.update();
    }
    this.draw();
  }

  private fit(): void {
    if (!this.renderer) return;
    const width = this.host.clientWidth;
    const height = Math.max(200, Math.round(width * 0.75));
    this.renderer.setSize(width, height);
    this.camera.aspect = width / height;
    this.camera.updateProjectionMatrix();
    this.draw();
  }

  draw(): void {
    if (!this.renderer || this.frame) return;
    this.frame = requestAnimationFrame(() => {
      this.frame = 0;
      this.renderer!.render(this.scene, this.camera);
    });
  }

  dispose(): void {
    this.resize.disconnect();
    this.controls?.dispose();
    this.renderer?.dispose();
    this.renderer?.forceContextLoss();
  }
}

/** The centre and the largest half-extent of the unit sphere and the clouds, scaled; the
 * clouds' 1st to 99th percentiles, so that a few wild readings do not shrink the view. */
function bounds(clouds: Float32Array[], scale: number): [THREE.Vector3, number] {
  const axes: number[][] = [[], [], []];
  for (const xyz of clouds) {
    const n = Math.floor(xyz.length / 3);
    // A sample of the points is enough.
    const step = Math.max(1, Math.floor(n / 5000));
    for (let i = 0; i < n; i += step) for (let k = 0; k < 3; k++) axes[k].push(xyz[3 * i + k] * scale);
  }
  const lo = new THREE.Vector3(-1, -1, -1), hi = new THREE.Vector3(1, 1, 1);
  axes.forEach((values, k) => {
    const finite = values.filter(Number.isFinite).sort((a, b) => a - b);
    if (finite.length === 0) return;
    const at = (q: number) => finite[Math.min(finite.length - 1, Math.floor(q * finite.length))];
    lo.setComponent(k, Math.min(-1, at(0.01)));
    hi.setComponent(k, Math.max(1, at(0.99)));
  });
  const size = hi.clone().sub(lo);
  return [lo.clone().add(hi).multiplyScalar(0.5), Math.max(size.x, size.y, size.z) / 2];
}

function replace(group: THREE.Group, child: THREE.Object3D | null): void {
  for (const old of [...group.children]) {
    group.remove(old);
    old.traverse((o) => {
      if (o instanceof THREE.Mesh || o instanceof THREE.Points || o instanceof THREE.LineSegments) {
        o.geometry.dispose();
        (Array.isArray(o.material) ? o.material : [o.material]).forEach((m: THREE.Material) => m.dispose());
      }
    });
  }
  if (child) group.add(child);
}

/** A cloud of at most MAX_POINTS of `xyz` (evenly spaced through the recording), scaled. */
function cloud(xyz: Float32Array, scale: number, color: number): THREE.Points | null {
  const n = Math.floor(xyz.length / 3);
  if (n === 0) return null;
  const step = Math.max(1, Math.ceil(n / MAX_POINTS));
  const shown = new Float32Array(Math.ceil(n / step) * 3);
  let k = 0;
  for (let i = 0; i < n; i += step) {
    shown[k++] = xyz[3 * i] * scale;
    shown[k++] = xyz[3 * i + 1] * scale;
    shown[k++] = xyz[3 * i + 2] * scale;
  }
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(shown.subarray(0, k), 3));
  const material = new THREE.PointsMaterial({ color, size: 0.02, sizeAttenuation: true });
  return new THREE.Points(geometry, material);
}

/** The unit sphere, and each missing region as a red cap of its share of the sphere. */
function sphere(missing: MissingDirection[]): THREE.Group {
  const group = new THREE.Group();
  const wire = new THREE.LineSegments(
    new THREE.WireframeGeometry(new THREE.SphereGeometry(1, 24, 12)),
    new THREE.LineBasicMaterial({ color: 0xb0b0b0, transparent: true, opacity: 0.5 }),
  );
  wire.rotation.x = Math.PI / 2;
  group.add(wire);
  const up = new THREE.Vector3(0, 1, 0);
  for (const m of missing) {
    // A cap of solid angle 4π·f has half-angle acos(1 − 2f).
    const half = Math.acos(Math.max(-1, 1 - 2 * m.fraction));
    const cap = new THREE.Mesh(
      new THREE.SphereGeometry(1.005, 32, 8, 0, 2 * Math.PI, 0, half),
      new THREE.MeshBasicMaterial({ color: 0xd02020, transparent: true, opacity: 0.35, side: THREE.DoubleSide }),
    );
    const direction = new THREE.Vector3(...m.direction).normalize();
    cap.quaternion.setFromUnitVectors(up, direction);
    group.add(cap);
    group.add(new THREE.ArrowHelper(direction, new THREE.Vector3(), 1.45, 0xd02020, 0.12, 0.07));
  }
  return group;
}

function axes(): THREE.Group {
  const group = new THREE.Group();
  const colours = [0xc03030, 0x30a030, 0x3050c0];
  ['x', 'y', 'z'].forEach((name, k) => {
    const end = new THREE.Vector3(k === 0 ? 1.25 : 0, k === 1 ? 1.25 : 0, k === 2 ? 1.25 : 0);
    const line = new THREE.Line(
      new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(), end]),
      new THREE.LineBasicMaterial({ color: colours[k] }),
    );
    group.add(line);
    const label = text(name, colours[k]);
    label.position.copy(end.multiplyScalar(1.1));
    group.add(label);
  });
  return group;
}

function text(value: string, color: number): THREE.Sprite {
  const canvas = document.createElement('canvas');
  canvas.width = canvas.height = 64;
  const g = canvas.getContext('2d')!;
  g.fillStyle = `#${color.toString(16).padStart(6, '0')}`;
  g.font = 'bold 44px sans-serif';
  g.textAlign = 'center';
  g.textBaseline = 'middle';
  g.fillText(value, 32, 34);
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(canvas) }));
  sprite.scale.set(0.15, 0.15, 0.15);
  return sprite;
}
